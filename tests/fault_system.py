"""A system of the plant and the fault-injection FMU (tests/fault_fmus/) in the valve's place, fed by the
road: ``SSD.format(build=FOLDER, fault=FMU)``, ``build`` the folder of pneucosim's FMUs."""

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="faults">
  <ssd:System name="faults">
    <ssd:Elements>
      <ssd:Component name="road" source="{build}/RoadProfile.fmu"/>
      <ssd:Component name="plant" source="{build}/PneumaticQuarterCar.fmu"/>
      <ssd:Component name="fault" source="{fault}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="road" startConnector="z_r" endElement="plant" endConnector="z_r"/>
      <ssd:Connection startElement="road" startConnector="zdot_r" endElement="plant" endConnector="zdot_r"/>
      <ssd:Connection startElement="fault" startConnector="mdot" endElement="plant" endConnector="mdot"/>
      <ssd:Connection startElement="plant" startConnector="P" endElement="fault" endConnector="P"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
