"""Point the ROS wheels' exported CMake include dirs at this interpreter and this numpy.

The wheels are built on a manylinux image whose Python lives in /opt/python/cpXY-cpXY; their
``*__rosidl_generator_pyExport.cmake`` files name that Python's include dir and numpy's include
dir, which do not exist here, so building any interface package against them fails.
"""

import re
import sys
import sysconfig
from pathlib import Path

import numpy


def main(prefix: str) -> int:
    python_inc = sysconfig.get_paths()['include']
    numpy_inc = numpy.get_include()
    fixed = 0
    for path in Path(prefix, 'share').glob('**/*__rosidl_generator_pyExport*.cmake'):
        text = path.read_text()
        new = re.sub(r'/opt/python/[^/";]+/include/python[0-9.]+', python_inc, text)
        new = re.sub(r'/opt/python/[^";]+/site-packages/numpy/(_core|core)/include', numpy_inc, new)
        if new != text:
            path.write_text(new)
            fixed += 1
    print(f'{fixed} CMake export files pointed at {python_inc} and {numpy_inc}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
