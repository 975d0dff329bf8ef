<?xml version="1.0" encoding="UTF-8"?>
<calibration>
  <projection>frame</projection>
  <width>3840</width>
  <height>2160</height>
  <resolution width="4000000000" height="2160"/>
  <f>3740.5</f>
  <cx>4.5</cx>
  <cy>-2.0</cy>
  <k1>-0.01</k1>
</calibration>
