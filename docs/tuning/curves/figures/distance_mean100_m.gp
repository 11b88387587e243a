reset
set datafile separator ','
set key outside bottom center horizontal
set grid
set xlabel 'policy steps (imitation + PPO)'
set ylabel 'distance per episode, m (last 100)'
plot 'distance_mean100_m-0.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 1 notitle, \
     'distance_mean100_m-0.csv' using 1:2 with lines lw 2 lc 1 title 'baseline_seeds/trials/c000-s0 + 2 more seed(s) (mean)', \
     'distance_mean100_m-1.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 2 notitle, \
     'distance_mean100_m-1.csv' using 1:2 with lines lw 2 lc 2 title 'baseline_batch/trials/c000-s0 + 2 more seed(s) (mean)', \
     'distance_mean100_m-2.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 3 notitle, \
     'distance_mean100_m-2.csv' using 1:2 with lines lw 2 lc 3 title 'baseline_obs_norm/trials/c000-s0 + 4 more seed(s) (mean)'
