# The shipped recon.yaml with the placement search's fresh starts on the axis of the touched
# walls (keys not named here keep the shipped values): a circle fitted to the side-facing patch
# points places a bottle's, can's or cup's centre to a millimetre, the per-yaw training codes are
# matched there, and a +-5 mm offset grid around it replaces the +-2 cm grid around the told
# centre (results.md, "Placement from touch": the touched walls' axis). Offline, ratio of mean
# CD30k to the known placement's, procedural / real: seed 0 8.3x / 1.07x (shipped 2.83x /
# 3.32x), seed 1 21.5x / 1.29x (shipped 8.5x / 1.15x): a mug's or camera's box centre lies
# 13-20 mm off that axis, and single objects move either way. Not shipped. (Measured before
# touch_axis_centre refitted without off-circle points, session 20.)
#   evaluate ... --placement estimate --recon-config <this file>
placement:
  offset_centre: touches   # the grid around the touched walls' axis (told centre if < 120 deg)
  offset_steps: 3          # 3 x 3 offsets ...
  offset_range: 0.025      # ... within +-0.025 of it (normalised; 5 mm at 0.2 m)
