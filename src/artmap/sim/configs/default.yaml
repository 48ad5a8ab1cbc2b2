# Mapper config used by `artmap demo`, `artmap simulate` and `artmap experiment`
# (override with --config). It is artmap's defaults (artmap.config.ArtmapConfig) with
# the deterministic inline stabilizer, so every run is reproducible.
#
# No simulator-specific tuning: the same defaults are what `artmap map` and the ROS node
# use. `paper.yaml` beside this file is the paper's pipeline as written (for comparison);
# benchmarks/experiment_targets.md has both runs.
manager:
  stabilizer: inline
