schema_version: 1
stages:
  x: {plugin: "\u0000"}
