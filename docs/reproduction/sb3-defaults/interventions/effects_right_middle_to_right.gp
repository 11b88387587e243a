reset
set datafile separator ','
set datafile missing 'nan'
set key autotitle columnhead
set style data histograms
set style histogram errorbars gap 2 lw 1
set style fill solid 0.7 border -1
set yrange [0:1]
set ylabel 'P(lane change changed)'
set grid ytics
set key outside right top
plot 'effects_right_middle_to_right.csv' using 2:3:4:xtic(1) title 'remove', 'effects_right_middle_to_right.csv' using 5:6:7 title 'closer', 'effects_right_middle_to_right.csv' using 8:9:10 title 'further', 'effects_right_middle_to_right.csv' using 11:12:13 title 'slower', 'effects_right_middle_to_right.csv' using 14:15:16 title 'faster', 'effects_right_middle_to_right.csv' using 17:18:19 title 'freeze'
