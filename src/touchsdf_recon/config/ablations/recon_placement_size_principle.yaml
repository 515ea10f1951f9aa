# The shipped recon.yaml with the sensors' free space and the size principle in the placement
# search's ranking (keys not named here keep the shipped values): of hypotheses that explain
# the touches alike, the one with less surface wins (placement.area_exponent; results.md,
# "Placement from touch", the size principle). Offline, float32, two draws: see results.md.
# Not shipped.
#   evaluate ... --placement estimate --recon-config <this file>
sensor_free_space:
  enabled: true
placement:
  area_exponent: 1.0
