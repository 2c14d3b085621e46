#!/usr/bin/env python3
"""rosidl's own type description of one interface that no installed package ships: converts the
.msg/.srv text on stdin to IDL with rosidl_adapter and runs rosidl_generator_type_description over
it, against the installed packages' .json files (SHARE: the share/ folder of a ROS 2 installation
or of the Kilted wheels' venv), and prints the generated .json (type description and hashes).

    python rosidl_type_hash.py SHARE pkg/msg/Name < Name.msg

tests/type_hash.rs uses it for tf2_msgs/msg/TFMessage (no wheel ships tf2_msgs), so that geoflat's
hash of it is checked against rosidl's code, not against a number copied from somewhere.
No DDS here.
"""
import contextlib
import json
import pathlib
import sys
import tempfile

from rosidl_adapter.msg import convert_msg_to_idl
from rosidl_adapter.srv import convert_srv_to_idl
from rosidl_generator_type_description import generate_type_hash


def main():
    share, type_name = pathlib.Path(sys.argv[1]), sys.argv[2]
    pkg, kind, name = type_name.split("/")
    with tempfile.TemporaryDirectory() as tmp:
        base = pathlib.Path(tmp)
        (base / kind).mkdir()
        src = pathlib.Path(kind) / f"{name}.{kind}"
        (base / src).write_text(sys.stdin.read(), encoding="utf-8")
        convert = convert_msg_to_idl if kind == "msg" else convert_srv_to_idl
        with contextlib.redirect_stdout(sys.stderr):  # rosidl_adapter reports on stdout
            convert(base, pkg, src, base / "idl" / kind)
        args = {
            "package_name": pkg,
            "output_dir": str(base / "out"),
            "idl_tuples": [f"{base / 'idl'}:{kind}/{name}.idl"],
            "include_paths": [f"{p.name}:{p}" for p in sorted(share.iterdir()) if p.is_dir()],
        }
        (base / "args.json").write_text(json.dumps(args), encoding="utf-8")
        with contextlib.redirect_stdout(sys.stderr):
            out = generate_type_hash(str(base / "args.json"))
        sys.stdout.write(pathlib.Path(out[0]).read_text(encoding="utf-8"))


if __name__ == "__main__":
    main()
