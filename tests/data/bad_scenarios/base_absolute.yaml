# expect: is absolute
base: /etc/passwd
