# Detector comparison on real labelled nadir images (safeland.source.labelled): the paper's Canny
# detector as published, with the plugin's defaults, and the terrain filter after it, scored
# against the images' labels. LoveDA by default (three rural tiles, 0.3 m/px); other sets:
#
#   safeland compare configs/compare_real.yaml --out out/compare_real
#   safeland compare configs/compare_real.yaml --set 'camera.images=${data_dir}/aerial_labelled/isprs_vaihingen' \
#     --set camera.image_suffix=_image --set camera.label_suffix=_labels \
#     --set camera.classes=configs/classes/isprs_vaihingen.yaml --set camera.metres_per_px=0.09
#
# The data is read from $SAFELAND_DATA_DIR (default ../shared/data beside the checkout), never copied.
schema_version: 1
stages:
  camera:
    plugin: safeland.source.labelled
    params:
      images: ${data_dir}/aerial_labelled/loveda
      image_suffix: _image
      label_suffix: _labels
      classes: classes/loveda.yaml
      metres_per_px: 0.3
  canny:                 # the paper's Stage 1 as published
    plugin: safeland.detector.canny_plz
    params: {blur_ksize_px: 0, depth_check_m: 0, edge_guard: false}
    inputs: {frame: camera.frame}
  canny_default:         # the plugin's defaults (configs/paper_as_published.yaml)
    plugin: safeland.detector.canny_plz
    inputs: {frame: camera.frame}
  terrain:               # configs/paper.yaml: the defaults with the terrain filter
    plugin: safeland.filter.terrain
    inputs: {frame: camera.frame, zones: canny_default.zones}
