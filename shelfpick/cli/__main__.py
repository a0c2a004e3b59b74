from shelfpick.cli.main import main

main()
