# The shipped recon.yaml with active-touch candidates kept 1 cm from every touched point, as
# shipped until session 23 (2.5 cm since; keys not named here keep the shipped values). The
# information score comes from a linearised posterior that is confident where the fit is wrong
# (mug:1000's handle, the water bottle), and close touches see less of the shape (results.md,
# "Active touch"). docs/results/active_active_*_1cm.csv were measured so:
#   evaluate ... --strategy active --fit-every-touch --recon-config <this file>
active_touch:
  min_separation_m: 0.01
