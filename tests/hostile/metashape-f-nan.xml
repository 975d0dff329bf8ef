<?xml version="1.0" encoding="UTF-8"?>
<calibration>
  <projection>frame</projection>
  <width>3840</width>
  <height>2160</height>
  <resolution width="3840" height="2160"/>
  <f>nan</f>
  <cx>4.5</cx>
  <cy>-2.0</cy>
  <k1>-0.01</k1>
</calibration>
