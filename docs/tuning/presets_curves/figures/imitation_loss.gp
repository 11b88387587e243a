reset
set datafile separator ','
set key outside bottom center horizontal
set grid
set xlabel 'policy steps (imitation + PPO)'
set ylabel 'imitation loss'
plot 'imitation_loss-2.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 3 notitle, \
     'imitation_loss-2.csv' using 1:2 with lines lw 2 lc 3 title 'attention2-s0 + 4 more seed(s) (mean)', \
     'imitation_loss-3.csv' using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc 4 notitle, \
     'imitation_loss-3.csv' using 1:2 with lines lw 2 lc 4 title 'sb3-attention2-s0 + 2 more seed(s) (mean)'
