reset
set datafile separator ','
set key outside bottom center horizontal
set grid
set xlabel 'policy steps (imitation + PPO)'
set ylabel 'explained variance of the value'
plot 'explained_variance-0.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 1 notitle, \
     'explained_variance-0.csv' using 1:2 with lines lw 2 lc 1 title 'baseline_seeds/trials/c000-s0 + 2 more seed(s) (mean)', \
     'explained_variance-1.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 2 notitle, \
     'explained_variance-1.csv' using 1:2 with lines lw 2 lc 2 title 'baseline_batch/trials/c000-s0 + 2 more seed(s) (mean)', \
     'explained_variance-2.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 3 notitle, \
     'explained_variance-2.csv' using 1:2 with lines lw 2 lc 3 title 'baseline_obs_norm/trials/c000-s0 + 4 more seed(s) (mean)'
