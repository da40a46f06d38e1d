# LoveDA labels (single-channel ids; ../shared/data/aerial_labelled/README.md).
encoding: id
classes:
  - {value: 0, name: no data, role: ignore}
  - {value: 1, name: background, role: landable}
  - {value: 2, name: building, role: obstacle}
  - {value: 3, name: road, role: road}
  - {value: 4, name: water, role: water}
  - {value: 5, name: barren, role: landable}
  - {value: 6, name: forest, role: obstacle}
  - {value: 7, name: agricultural, role: landable}
