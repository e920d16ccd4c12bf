from manipctl.cli import main

main()
