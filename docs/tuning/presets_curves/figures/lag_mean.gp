reset
set datafile separator ','
set key outside bottom center horizontal
set grid
set xlabel 'policy steps (imitation + PPO)'
set ylabel 'policy lag of the batch (service)'
plot 'lag_mean-0.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 1 notitle, \
     'lag_mean-0.csv' using 1:2 with lines lw 2 lc 1 title 'baseline-s0 + 4 more seed(s) (mean)', \
     'lag_mean-2.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 3 notitle, \
     'lag_mean-2.csv' using 1:2 with lines lw 2 lc 3 title 'attention2-s0 + 4 more seed(s) (mean)'
