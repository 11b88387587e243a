reset
set datafile separator ','
set key outside below horizontal
set grid
set offsets graph 0.05, graph 0.05, graph 0.05, graph 0.05
set xlabel 'model.attention_heads'
set ylabel 'objective'
plot 'param1.csv' every ::1 using 1:($3==1?$2:1/0) with points pt 7 ps 1.2 title 'within the constraints', \
     'param1.csv' every ::1 using 1:($3==0?$2:1/0) with points pt 6 ps 1.2 title 'outside'
