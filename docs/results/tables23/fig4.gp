# gnuplot fig4.gp (run in this folder): the paper's Fig. 4 from the .dat files
set terminal pngcairo size 800,560 noenhanced
set datafile missing 'NaN'
set key bottom right
set grid
set output 'fig4_error_cdf.png'
set xlabel 'depth error threshold (m)'
set ylabel 'fraction of pixels with error below'
set yrange [0:1]
plot 'fig4_error_cdf.dat' using 1:2 with lines lw 2 title "SGBM (raw) (RGBx2)", \
     'fig4_error_cdf.dat' using 1:3 with lines lw 2 title "ELAS (raw) (RGBx2)", \
     'fig4_error_cdf.dat' using 1:4 with lines lw 2 title "D3-Net mono (RGB)", \
     'fig4_error_cdf.dat' using 1:5 with lines lw 2 title "FuseNet-D (RGB+D_SGBM)", \
     'fig4_error_cdf.dat' using 1:6 with lines lw 2 title "Multi-task (RGB+D_SGBM)", \
     'fig4_error_cdf.dat' using 1:7 with lines lw 2 title "Multi-task (RGB+D_ELAS)", \
     'fig4_error_cdf.dat' using 1:8 with lines lw 2 title "Multi-task, non-residual depth head (RGB+D_SGBM)"
set output 'fig4_rms_by_distance.png'
set key top left
set xlabel 'GT distance (m)'
set ylabel 'RMS (m)'
set yrange [0:*]
set xrange [0:10]
plot 'fig4_rms_by_distance.dat' using 1:2 with linespoints lw 2 title "SGBM (raw) (RGBx2)", \
     'fig4_rms_by_distance.dat' using 1:3 with linespoints lw 2 title "ELAS (raw) (RGBx2)", \
     'fig4_rms_by_distance.dat' using 1:4 with linespoints lw 2 title "D3-Net mono (RGB)", \
     'fig4_rms_by_distance.dat' using 1:5 with linespoints lw 2 title "FuseNet-D (RGB+D_SGBM)", \
     'fig4_rms_by_distance.dat' using 1:6 with linespoints lw 2 title "Multi-task (RGB+D_SGBM)", \
     'fig4_rms_by_distance.dat' using 1:7 with linespoints lw 2 title "Multi-task (RGB+D_ELAS)", \
     'fig4_rms_by_distance.dat' using 1:8 with linespoints lw 2 title "Multi-task, non-residual depth head (RGB+D_SGBM)"
