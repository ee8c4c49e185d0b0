# A voxel robot body in EvoGym's encoding.

# Voxel types (values of `voxels`).
uint8 EMPTY=0
uint8 RIGID=1
uint8 SOFT=2
uint8 H_ACTUATOR=3
uint8 V_ACTUATOR=4

# Canonical id of the body (pgde_core.body_hash: the grid cropped to its bounding box, hashed).
string id
# Number of rows of the grid.
uint16 height
# Number of columns of the grid.
uint16 width
# height*width voxel types, row-major, row 0 at the top (as EvoGym's structure arrays).
uint8[] voxels
# How the body was made: "init", "mutation", "diffusion", "random", "cppn" (a CPPN-NEAT genome) or "external".
string origin
# Ids of the bodies it was made from (empty for "init", "diffusion", "random", "cppn").
string[] parent_ids
