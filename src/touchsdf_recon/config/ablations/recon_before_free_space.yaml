# The shipped recon.yaml before session 22 (keys not named here keep the shipped values): no
# free space from the sensors' poses, the placement search ranked by its fit loss alone, and
# every piece of the final mesh kept. The tables made before session 22 used it; results.md
# compares it with the shipped configuration ("Placement from touch", the size principle).
#   evaluate ... --recon-config <this file>
sensor_free_space:
  enabled: false
placement:
  area_exponent: 0.0
final_meshing:
  keep_largest_component: false
