image: steps.pgm
mode: trinary
resolution: 0.1
origin: [0, 0, 0.0]
