# Preset: the default virtual lab with the notch off-centre, at 350 mm.
# A notch at midspan is not a discriminating test of the updating (METHOD.md
# Sec. 7); this one is. Applied over the default config:
#   acquire --sim --preset offcentre-notch --out test.h5
#   acquire config --preset offcentre-notch    (prints the merged config)
sim:
  notch:
    position: 0.35
