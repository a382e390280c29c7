# expect: platform.motor.resistance_ohm: Input should be a finite number
platform: {motor: {resistance_ohm: .nan}}
