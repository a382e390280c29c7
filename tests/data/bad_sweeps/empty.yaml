# expect: got an empty file
