<PAMDataset>
  <PAMRasterBand band="1">
    <Metadata>
      <MDI key="STATISTICS_MAXIMUM">2050</MDI>
      <MDI key="STATISTICS_MEAN">1831.8194048871</MDI>
      <MDI key="STATISTICS_MINIMUM">1761</MDI>
      <MDI key="STATISTICS_STDDEV">62.928703768326</MDI>
      <MDI key="STATISTICS_VALID_PERCENT">100</MDI>
    </Metadata>
  </PAMRasterBand>
</PAMDataset>
