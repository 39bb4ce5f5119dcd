"""Security for real deployments: credentials, TLS certificates and the Zenoh ACL.

On by default outside the simulator (deploy/vehicle.toml, deploy/surface.toml). Secrets never
live in the repo: ``seapick keys init --out DIR`` makes them, every secret file mode 0600, and
launch files name the directory.
"""
