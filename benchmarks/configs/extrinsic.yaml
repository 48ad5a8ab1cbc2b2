# issue 12: the lidar-camera extrinsic refined on the run's own depth (lidar.extrinsic_refinement)
before: {lidar: {extrinsic_refinement: {enabled: false}}}
refine: {lidar: {extrinsic_refinement: {enabled: true}}}
refine-margin-0.05: {lidar: {extrinsic_refinement: {enabled: true}, static_map: {margin: 0.05}}}
margin-0.05: {lidar: {static_map: {margin: 0.05}}}
camera: {sensors: camera}
lidar: {sensors: lidar}
