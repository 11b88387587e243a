reset
set datafile separator ','
set key outside below horizontal
set grid
set xtics ('true' 0)
set xrange [-0.5:0.5]
set xlabel 'imitation.deterministic_actions'
set ylabel 'objective'
plot 'param1.csv' every ::1 using 1:($3==1?$2:1/0) with points pt 7 ps 1.2 title 'within the constraints', \
     'param1.csv' every ::1 using 1:($3==0?$2:1/0) with points pt 6 ps 1.2 title 'outside'
