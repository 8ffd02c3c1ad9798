# The paper's BEV grid (DESIGN.md §2): 10 x 10 m in front of the sensor, 608 x 608 cells
# (0.016447 m per cell), z window 3.5 m from 0.5 m below the sensor.
min_x: 0.0
max_x: 10.0
min_y: -5.0
max_y: 5.0
min_z: -0.5
max_z: 3.0
rows: 608
cols: 608
