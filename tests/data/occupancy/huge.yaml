# A PGM whose width x height overflows a long (4611686018427387905 x 4):
# both readers must refuse it (firmware_sim's once wrote past its buffer).
image: huge.pgm
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
