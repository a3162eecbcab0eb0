image: steps.pgm
mode: trinary
resolution: 0.1
origin: [0, 0, 0.0]
negate: 1
occupied_thresh: 0.5
free_thresh: 0.25
