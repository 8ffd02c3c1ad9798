from coopmap.cli import main

main()
