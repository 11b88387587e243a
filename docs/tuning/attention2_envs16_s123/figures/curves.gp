reset
set datafile separator ','
set key bottom right
set grid
set xlabel 'PPO env steps'
set ylabel 'training return (last 100 episodes)'
plot 'curve-c000-s1.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s1', \
     'curve-c000-s2.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s2', \
     'curve-c000-s3.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s3'
