reset
set datafile separator ','
set key outside bottom center horizontal
set grid
set xlabel 'policy steps (imitation + PPO)'
set ylabel 'distance per episode, m (last 100)'
plot 'distance_mean100_m-0.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 1 notitle, \
     'distance_mean100_m-0.csv' using 1:2 with lines lw 2 lc 1 title 'baseline-s0 + 4 more seed(s) (mean)', \
     'distance_mean100_m-1.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 2 notitle, \
     'distance_mean100_m-1.csv' using 1:2 with lines lw 2 lc 2 title 'sb3-baseline-s0 + 2 more seed(s) (mean)', \
     'distance_mean100_m-2.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 3 notitle, \
     'distance_mean100_m-2.csv' using 1:2 with lines lw 2 lc 3 title 'attention2-s0 + 4 more seed(s) (mean)', \
     'distance_mean100_m-3.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 4 notitle, \
     'distance_mean100_m-3.csv' using 1:2 with lines lw 2 lc 4 title 'sb3-attention2-s0 + 2 more seed(s) (mean)'
