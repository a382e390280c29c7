duration: 1.0
