# expect: duration: Input should be a valid number
duration: ten seconds
