# Preset: the default virtual lab with a double hit (the hammer bounces back
# 2 ms later at 30 % of the peak), to exercise the trigger's double-hit check.
sim:
  hammer:
    double_hit: {delay: 0.002, ratio: 0.3}
