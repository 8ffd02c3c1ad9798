# The paper's region on a coarser 320 x 320 grid (0.03125 m per cell), for quick runs.
min_x: 0.0
max_x: 10.0
min_y: -5.0
max_y: 5.0
min_z: -0.5
max_z: 3.0
rows: 320
cols: 320
