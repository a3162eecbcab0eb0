# A P2 PGM with a pixel (300) above its maxval (255): both readers refuse it.
image: above.pgm
resolution: 0.1
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
