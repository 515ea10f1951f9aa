# The current reconstruction of the object from all touches so far.
# Topic: reconstruction (reliable, transient local).

# stamp: time of the fit; frame_id: frame of mesh, normally "world".
std_msgs/Header header

string object_id

# Number of touches (LocalSurface messages) the fit used, and their ids.
uint32 num_touches
uint32[] touch_ids

# Marching-cubes mesh of the fitted SDF's zero level set, in header.frame_id, metres. Empty when the SDF has
# no zero crossing.
shape_msgs/Mesh mesh

# Fitted DeepSDF latent code (auto-decoder input) and the test-time optimisation that produced it.
float32[] latent
float32 loss                 # final clamped-L1 fit loss (normalised units)
uint32 iterations            # optimiser iterations run
float32 optimisation_time    # seconds
float32 meshing_time         # seconds
uint32 mesh_resolution       # effective marching-cubes grid resolution per axis

# Accuracy against ground truth (ObjectInfo.mesh_uri), NaN without one: Chamfer distance (squared
# distances, 2048 samples per surface, normalised object frame) and F-score at 1% of the bbox diagonal.
float32 chamfer_distance
float32 fscore_1pct
