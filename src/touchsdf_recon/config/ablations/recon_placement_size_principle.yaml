# The shipped recon.yaml with the sensors' free space, the size principle in the placement
# search's ranking and the final mesh's largest piece alone (keys not named here keep the
# shipped values): of hypotheses that explain the touches alike, the one with less outer
# surface wins (placement.area_exponent: loss * convex-hull area; results.md, "Placement from
# touch", the size principle). Offline, float32, two draws of the 22 placement objects: mean
# CD30k 3.85x / 0.97x the known fit (procedural / real; 14.2x / 0.97x with the floating blobs
# that mug:1000 grows beside it, which keep_largest_component drops), against the shipped
# search's 4.5x / 2.2x. Not shipped.
#   evaluate ... --placement estimate --recon-config <this file>
sensor_free_space:
  enabled: true
placement:
  area_exponent: 1.0
final_meshing:
  keep_largest_component: true
