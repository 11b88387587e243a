reset
set datafile separator ','
set key bottom right
set grid
set xlabel 'PPO env steps'
set ylabel 'training return (last 100 episodes)'
plot 'curve-c000-s0.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s0', \
     'curve-c000-s2.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s2', \
     'curve-c001-s0.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c001-s0', \
     'curve-c001-s2.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c001-s2', \
     'curve-c002-s0.csv' every ::1 using 1:2 with lines lw 1.5 lc 3 title '#3 c002-s0', \
     'curve-c002-s2.csv' every ::1 using 1:2 with lines lw 1.5 lc 3 title '#3 c002-s2'
