# expect: analysis window
duration: 5.0
analysis: {window_start_s: 10.0}
