# expect: faults.0 (sensor_bias): unknown agent
faults: [{kind: sensor_bias, agent: agent9, value: 0.01}]
