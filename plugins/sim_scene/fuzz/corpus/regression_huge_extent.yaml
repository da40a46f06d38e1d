# A 200 km ground: the texture noise grids were sized in metres, not in mosaic pixels (4.4 GB
# for the 6 m octave; libFuzzer: out-of-memory, malloc(4479892624)). Each grid now has at most the
# mosaic's pixel count.
ground:
  extent_m: [-100000, -100000, 100000, 100000]
