# issue 12: lidar returns on the world's occupancy map are background (lidar.static_map)
fusion-no-map: {lidar: {static_map: {enabled: false}}}
fusion: {}
lidar-no-map: {sensors: lidar, lidar: {static_map: {enabled: false}}}
lidar: {sensors: lidar}
camera: {sensors: camera}
