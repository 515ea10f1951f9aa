# Active touch from 8x the proposal points (48000 uniform box points projected onto the predicted
# surface instead of 6000). Of 6000 points in the [-1, 1]^3 box only about 150 lie within 0.1 of a
# 0.2 m object's surface and reach it, so the 768 candidates the shipped config asks for were
# never there: after the table, the 2.5 cm from every touch and the press tests 2-30 remain (a
# camera at 7 touches: 2). The other keys keep the shipped values.
#   evaluate ... --strategy active --recon-config src/touchsdf_recon/config/ablations/recon_active_proposals8x.yaml
active_touch:
  proposal_points: 48000
