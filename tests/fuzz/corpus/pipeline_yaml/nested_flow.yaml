schema_version: 1
stages: {a: {plugin: safeland.source.sim_scene, params: {set: [[[[[[[[{x: [1, 2, {y: [3]}]}]]]]]]]]}}}
