"""The package manifest is format 3, ament_python, and names what the code imports."""
import xml.etree.ElementTree as ET
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]


def test_manifest():
    root = ET.parse(PACKAGE / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'ctr_msgs_py'
    assert root.find('export').findtext('build_type') == 'ament_python'
    depends = {e.text for e in root.findall('exec_depend')}
    assert 'rclpy' in depends
    assert (PACKAGE / 'resource' / 'ctr_msgs_py').exists()
