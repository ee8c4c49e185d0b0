#!/usr/bin/env python3
"""PGDE ros2 shim: the few `ros2` verbs PGDE needs, for venvs with ROS 2 wheels but no ros2cli.

ros2cli is on neither PyPI nor Debian, so setup.sh installs this as .venv/bin/ros2 when no real
`ros2` exists.  It resolves executables exactly as ros2cli does: `ros2 run <pkg> <exe>` runs
<prefix>/lib/<pkg>/<exe> for the first prefix on AMENT_PREFIX_PATH that has package <pkg> in its
ament index.  Supported verbs: run, pkg list, pkg prefix, pkg executables.  Anything else is
refused with a message; on a real ROS 2 Jazzy install the real ros2cli is used instead.
"""

import os
import sys

USAGE = """usage: ros2 <verb> ...   (PGDE shim; supports only these verbs)
  ros2 run <package> <executable> [args...]
  ros2 pkg list
  ros2 pkg prefix <package>
  ros2 pkg executables [<package>]"""


def prefixes():
    return [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


def packages():
    """package name -> its prefix (first prefix wins, as in ament_index_python)."""
    found = {}
    for prefix in prefixes():
        index = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages')
        if os.path.isdir(index):
            for name in sorted(os.listdir(index)):
                found.setdefault(name, prefix)
    return found


def executables(pkg, prefix):
    libdir = os.path.join(prefix, 'lib', pkg)
    if not os.path.isdir(libdir):
        return []
    return sorted(f for f in os.listdir(libdir)
                  if os.path.isfile(os.path.join(libdir, f)) and os.access(os.path.join(libdir, f), os.X_OK))


def fail(msg):
    print(f'ros2: {msg}', file=sys.stderr)
    return 1


def main(argv):
    if not argv or argv[0] in ('-h', '--help'):
        print(USAGE)
        return 0 if argv else 2
    verb, rest = argv[0], argv[1:]
    pkgs = packages()
    if verb == 'run':
        if len(rest) < 2 or rest[0].startswith('-'):
            return fail('usage: ros2 run <package> <executable> [args...]')
        pkg, exe, args = rest[0], rest[1], rest[2:]
        if pkg not in pkgs:
            return fail(f"package '{pkg}' not found (AMENT_PREFIX_PATH: {os.environ.get('AMENT_PREFIX_PATH', '')!r}); "
                        'did you source pgde_ws/install/setup.bash?')
        path = os.path.join(pkgs[pkg], 'lib', pkg, exe)
        if exe not in executables(pkg, pkgs[pkg]):
            have = ', '.join(executables(pkg, pkgs[pkg])) or 'none'
            return fail(f"no executable '{exe}' in package '{pkg}' (it has: {have})")
        os.execv(path, [path] + args)
    if verb == 'pkg' and rest[:1] == ['list']:
        print('\n'.join(sorted(pkgs)))
        return 0
    if verb == 'pkg' and rest[:1] == ['prefix'] and len(rest) == 2:
        if rest[1] not in pkgs:
            return fail(f"package '{rest[1]}' not found")
        print(pkgs[rest[1]])
        return 0
    if verb == 'pkg' and rest[:1] == ['executables']:
        names = rest[1:] or sorted(pkgs)
        for name in names:
            if name not in pkgs:
                return fail(f"package '{name}' not found")
            for exe in executables(name, pkgs[name]):
                print(name, exe)
        return 0
    return fail(f"'{' '.join(argv[:2])}' is not supported by this shim (no ros2cli on PyPI); it supports:\n{USAGE}")


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
