reset
set datafile separator ','
set key bottom right
set grid
set xlabel 'PPO env steps'
set ylabel 'training return (last 100 episodes)'
plot 'curve-c000-s1.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s1', \
     'curve-c000-s3.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s3', \
     'curve-c000-s4.csv' every ::1 using 1:2 with lines lw 1.5 lc 1 title '#1 c000-s4', \
     'curve-c002-s1.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c002-s1', \
     'curve-c002-s3.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c002-s3', \
     'curve-c002-s4.csv' every ::1 using 1:2 with lines lw 1.5 lc 2 title '#2 c002-s4', \
     'curve-c001-s1.csv' every ::1 using 1:2 with lines lw 1.5 lc 3 title '#3 c001-s1', \
     'curve-c001-s3.csv' every ::1 using 1:2 with lines lw 1.5 lc 3 title '#3 c001-s3', \
     'curve-c001-s4.csv' every ::1 using 1:2 with lines lw 1.5 lc 3 title '#3 c001-s4'
