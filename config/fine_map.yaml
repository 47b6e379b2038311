# A 0.5 m map over the default 250 x 250 x 100 m volume (8x the voxels of the 1 m default):
#   cinepilot --config config/fine_map.yaml [other flags]
# Only the keys that differ from the defaults; every other key keeps its default
# (docs/config.md). Measured in docs/mapping.md ("Closed loop").
mapping:
  grid:
    resolution: 0.5          # [m]
    size: [500, 500, 200]    # voxels: the same volume as the 1 m default
  distance_budget:
    max_voxels: 300000       # work units per scan: the 1 m default 150000 scaled by 1 m / 0.5 m
