def main() -> int:
    raise SystemExit("mbd: command line not yet implemented")
