# expect: duration: Input should be less than or equal to 1000000
duration: 1.0e12
