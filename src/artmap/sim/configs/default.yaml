# Mapper config used by `artmap demo`, `artmap simulate` and `artmap experiment`
# (override with --config). It is the paper's defaults (artmap.config.ArtmapConfig) with
# the deterministic inline stabilizer, so every run is reproducible.
#
# Why no other changes: an ablation on office seeds 0-1 (both profiles, fusion) of a
# stronger final merge (manager.merge_distance_factor 1.5 / 2.0) and larger radius
# estimates (camera/lidar radius_scale 0.7) removed couch duplicates but merged distinct
# neighbouring objects: found % fell from 98.5 to 91 / 74 (ideal) and from 97 to 78 / 63
# (realistic). See benchmarks/experiment_targets.md.
manager:
  stabilizer: inline
