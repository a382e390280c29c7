# expect: is absolute
base: /etc/hostname
