# TU Graz drone frames, 5 regrouped classes (RGB colours; ../shared/data/aerial_labelled/README.md).
# The regrouping puts trees with grass ("soft") and roofs with paved ground ("landing").
encoding: rgb
classes:
  - {rgb: [155, 38, 182], name: obstacles, role: obstacle}
  - {rgb: [14, 135, 204], name: water, role: water}
  - {rgb: [124, 252, 0], name: soft surfaces, role: landable}
  - {rgb: [255, 20, 147], name: moving objects, role: moving}
  - {rgb: [169, 169, 169], name: landing zones, role: landable}
