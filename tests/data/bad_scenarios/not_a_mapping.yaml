# expect: a scenario must be a mapping
- duration
- 5
