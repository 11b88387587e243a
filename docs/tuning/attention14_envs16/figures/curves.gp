reset
set datafile separator ','
set key bottom right
set grid
set xlabel 'PPO env steps'
set ylabel 'training return (last 100 episodes)'
plot 'curve-c001-s2.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c001-s2', \
     'curve-c001-s3.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c001-s3', \
     'curve-c001-s4.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c001-s4'
